"""
Citations of the docs and the docs' own links resolve inside the repository (fast, no ROS).

* Every ``docs/<file>.md §N`` in the tree's .py, .md and .yaml files names an existing file and a
  heading numbered N in it (ranges ``§4.3-4.8`` and lists ``§5.6, §5.9`` check every number;
  ``§6.3 item 5`` also checks that the section has a numbered item 5). Any other mention of
  ``docs/<file>.md`` must name an existing file.
* Every relative Markdown link in README.md, CONTRIBUTING.md and docs/*.md points to an
  existing file and, with ``#anchor``, to a heading of that file (GitHub's anchor rules).
* No citation of the design notes by their old bare name (``paper-notes §...``) or of the
  design folder outside the repository remains.

The checkers take the repository root, so the last test runs them on a broken sample tree to
show that they fail.
"""

import os
import re

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

SKIP_DIRS = {'.git', '.venv', 'build', 'install', 'log', 'runs', '__pycache__', '.pytest_cache'}
SCANNED = ('.py', '.md', '.yaml', '.yml')

_NUM = r'\d+(?:\.\d+)*'
# docs/<file>.md, optionally closed by `` or `, then the section chain.
_DOC_REF = re.compile(r'docs/(?P<file>[\w.-]+?\.md)(?P<tail>`{0,2}\s*§'
                      rf'{_NUM}(?:\s*-\s*§?{_NUM}|\s*(?:,|/|;|and)\s*§{_NUM})*'
                      r'(?:\s+item\s+\d+)?)?')
_SECTION = re.compile(rf'§?({_NUM})')
_ITEM = re.compile(r'item\s+(\d+)$')
# The design notes' old name followed by a section, and paths into the design folder.
_STALE = re.compile(r'(?<![/\w])paper-notes(?:\.md)?`{0,2}\s+(?:§|Sec\.|trap\b|\d)'
                    r'|\.\./shared\b|\bshared/(?:design|seeds)\b')
_LINK = re.compile(r'\[[^\]]*\]\(([^)\s]+)\)')
_HEADING = re.compile(r'^(#{1,6})\s+(.*?)\s*#*\s*$')
_FENCE = re.compile(r'^\s*(```|~~~)')


def _tree_files(root, exts=SCANNED):
    """Yield the repository-relative paths of the scanned files under ``root``."""
    for base, dirs, files in os.walk(root):
        dirs[:] = sorted(d for d in dirs if d not in SKIP_DIRS and not d.endswith('.egg-info'))
        for name in sorted(files):
            path = os.path.join(base, name)
            # This file's broken samples are data, not citations.
            if name.endswith(exts) and os.path.abspath(path) != os.path.abspath(__file__):
                yield os.path.relpath(path, root)


def _read(path):
    with open(path, encoding='utf-8') as f:
        return f.read()


def _outside_fences(text):
    """Yield (line number, line) of the lines outside fenced code blocks."""
    fenced = False
    for n, line in enumerate(text.splitlines(), 1):
        if _FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            yield n, line


def github_anchor(title):
    """Return GitHub's anchor of a heading text (before de-duplication)."""
    text = re.sub(r'\[([^\]]*)\]\([^)]*\)', r'\1', title)      # a link keeps its text
    text = re.sub(r'[^\w\- ]', '', text.replace('`', '').lower())
    return text.replace(' ', '-')


def outline(path):
    """
    Return ({section number: body lines}, set of anchors) of a Markdown file.

    A heading "## 2. Title" or "### 2.6 Title" is section "2" / "2.6"; its body runs to the
    next heading.
    """
    sections, anchors, seen = {}, set(), {}
    current = None
    for _, line in _outside_fences(_read(path)):
        m = _HEADING.match(line)
        if m:
            title = m.group(2)
            anchor = github_anchor(title)
            k = seen.get(anchor, 0)
            seen[anchor] = k + 1
            anchors.add(anchor if k == 0 else f'{anchor}-{k}')
            num = re.match(rf'({_NUM})\.?(?:\s|$)', title)
            current = num.group(1) if num else None
            if current is not None:
                sections.setdefault(current, [])
            continue
        if current is not None:
            sections[current].append(line)
    return sections, anchors


def citation_errors(root):
    """Return (errors, number of section numbers checked) for every docs/ citation under root."""
    errors, checked, outlines = [], 0, {}
    for rel in _tree_files(root):
        for n, line in enumerate(_read(os.path.join(root, rel)).splitlines(), 1):
            for m in _DOC_REF.finditer(line):
                where = f'{rel}:{n}: {m.group(0)!r}'
                target = os.path.join(root, 'docs', m.group('file'))
                if not os.path.isfile(target):
                    errors.append(f'{where}: no file docs/{m.group("file")}')
                    continue
                tail = m.group('tail')
                if not tail:
                    continue
                if target not in outlines:
                    outlines[target] = outline(target)[0]
                sections = outlines[target]
                item = _ITEM.search(tail)
                chain = tail[:item.start()] if item else tail
                numbers = _SECTION.findall(chain)
                for num in numbers:
                    checked += 1
                    if num not in sections:
                        errors.append(f'{where}: docs/{m.group("file")} has no section {num}')
                if item and numbers and numbers[-1] in sections:
                    body = sections[numbers[-1]]
                    if not any(re.match(rf'\s*{item.group(1)}\.\s', b) for b in body):
                        errors.append(f'{where}: section {numbers[-1]} has no item '
                                      f'{item.group(1)}')
    return errors, checked


def link_errors(root):
    """Return (errors, number of links checked) of the relative links of the top-level docs."""
    docs_dir = os.path.join(root, 'docs')
    pages = [p for p in ('README.md', 'CONTRIBUTING.md') if os.path.isfile(os.path.join(root, p))]
    if os.path.isdir(docs_dir):
        pages += sorted(os.path.join('docs', f) for f in os.listdir(docs_dir) if f.endswith('.md'))
    errors, checked = [], 0
    for rel in pages:
        page = os.path.join(root, rel)
        for n, line in _outside_fences(_read(page)):
            for m in _LINK.finditer(re.sub(r'`[^`]*`', '', line)):
                href = m.group(1)
                if re.match(r'[a-z][a-z0-9+.-]*:', href):       # http:, https:, mailto:
                    continue
                checked += 1
                path, _, anchor = href.partition('#')
                target = os.path.normpath(os.path.join(os.path.dirname(page), path)) \
                    if path else page
                where = f'{rel}:{n}: ({href})'
                if not os.path.exists(target):
                    errors.append(f'{where}: no such file')
                elif anchor and target.endswith('.md') and anchor not in outline(target)[1]:
                    errors.append(f'{where}: no heading with anchor #{anchor}')
    return errors, checked


def stale_citations(root):
    """Return the lines that cite the design notes by their old name or outside the repo."""
    found = []
    for rel in _tree_files(root):
        for n, line in enumerate(_read(os.path.join(root, rel)).splitlines(), 1):
            if _STALE.search(line):
                found.append(f'{rel}:{n}: {line.strip()}')
    return found


def test_every_docs_citation_resolves():
    errors, checked = citation_errors(ROOT)
    assert not errors, '\n'.join(errors)
    assert checked >= 60, checked           # the code's ~70 citations were found and checked


def test_markdown_links_resolve():
    errors, checked = link_errors(ROOT)
    assert not errors, '\n'.join(errors)
    assert checked >= 5, checked


def test_no_bare_or_external_design_citations():
    found = stale_citations(ROOT)
    assert not found, '\n'.join(found)


def test_paper_notes_keep_the_cited_sections():
    """The numbers the code cites for the two traps and the acceptance items are there."""
    sections, _ = outline(os.path.join(ROOT, 'docs', 'paper-notes.md'))
    assert {'0.1', '0.2', '2.6', '2.9', '3.2', '4.8', '5.9', '6.1', '6.3'} <= set(sections)
    assert any('Eq. 12' in line for line in sections['0.1'])


def test_checkers_fail_on_a_broken_tree(tmp_path):
    """The checkers above find each kind of broken reference in a synthetic tree."""
    (tmp_path / 'docs').mkdir()
    (tmp_path / 'docs' / 'notes.md').write_text(
        '# Notes\n\n## 1. One\n\ntext\n\n### 1.2 Two: the sub-part\n\n1. first\n2. second\n'
        '\n```\n## 9. not a heading (in a fence)\n```\n', encoding='utf-8')
    good = ('"""See docs/notes.md §1.2 item 2, docs/notes.md §1-1.2 and docs/notes.md '
            '§1, §1.2."""\n')
    (tmp_path / 'good.py').write_text(good, encoding='utf-8')
    (tmp_path / 'README.md').write_text(
        '[notes](docs/notes.md#12-two-the-sub-part) and [top](#readme)\n\n## README\n',
        encoding='utf-8')
    assert citation_errors(tmp_path) == ([], 5)
    assert link_errors(tmp_path) == ([], 2)
    assert stale_citations(tmp_path) == []

    bad_refs = ['docs/notes.md §1.3', 'docs/notes.md §1-1.9', 'docs/notes.md §1.2 item 3',
                'docs/notes.md §9', 'docs/missing.md §1', 'docs/missing.md']
    (tmp_path / 'bad.py').write_text(''.join(f'# {r}\n' for r in bad_refs), encoding='utf-8')
    errors, _ = citation_errors(tmp_path)
    assert [e.split(':')[1] for e in errors] == ['1', '2', '3', '4', '5', '6'], errors

    (tmp_path / 'docs' / 'page.md').write_text(
        '[a](missing.md)\n[b](notes.md#no-such-heading)\n[c](../docs/notes.md#1-one)\n'
        '[d](https://example.org/x.md)\n', encoding='utf-8')
    errors, checked = link_errors(tmp_path)
    assert checked == 5 and len(errors) == 2, errors
    assert 'no such file' in errors[0] and '#no-such-heading' in errors[1]

    old = 'paper' + '-notes'               # split so that this file does not match itself
    (tmp_path / 'old.md').write_text(
        f'{old} §2.6\n{old} Sec. 3\n{old} 0.1\n{old} trap 1\n../' + 'shared/design/x.md\n'
        f'docs/{old}.md §2.6 and the {old}.md list are fine\n', encoding='utf-8')
    assert [s.split(':')[1] for s in stale_citations(tmp_path)] == ['1', '2', '3', '4', '5']


def test_the_docs_index_lists_every_doc():
    """docs/README.md links every page of docs/ (a newcomer finds each from one place)."""
    docs = os.path.join(ROOT, 'docs')
    with open(os.path.join(docs, 'README.md'), encoding='utf-8') as f:
        linked = set(_LINK.findall(f.read()))
    pages = {name for name in os.listdir(docs) if name.endswith('.md') and name != 'README.md'}
    assert pages - linked == set()
