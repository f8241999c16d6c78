"""
Campaigns: many runs of the formation (seeds x modes x parameters), one table, one report.

``aff-sitl campaign FILE.yaml`` reads a campaign file (:mod:`.spec`), flies every run with an
engine (:mod:`.engines`: the in-process loop or the real node graph), on Dask
(:mod:`.runner`: an embedded ``distributed.LocalCluster`` or an existing cluster), writes one
row per run to ``campaigns/<name>/results.parquet`` and ``.csv`` and draws the report
(:mod:`.report`).

Why here, in aff_bringup, and not in a package of its own on top of it: a campaign is
"what starts and drives runs", aff_bringup's layer; it is built from aff_bringup's run
configuration (:mod:`aff_bringup.runconfig`, so a ``node.param`` factor is checked exactly as
``aff-sitl run --config`` checks it), its in-process loop and its ``aff-sitl run``; and the
``aff-sitl`` command that dispatches ``campaign`` lives in aff_bringup, which could not import
a package above it (imports go down the layers only). Dask, distributed and pyarrow are
imported only inside the functions that use them, so ``aff-sitl run`` does not load them.
"""
