"""An out-of-tree guidance law for the AFF SITL: PD range keeping (docs/plugins.md)."""

from setuptools import find_packages, setup

setup(
    name='aff_pd_range',
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    # The SITL's guidance package (the law's base class, measurement and output types) and
    # aff_common (the ConfigError, the registry this law registers with).
    install_requires=['aff_common', 'aff_guidance'],
    zip_safe=True,
    maintainer='AFF SITL developers',
    maintainer_email='aff-sitl@example.org',
    description='PD range keeping on the LOS range and range rate: an example guidance plug-in.',
    license='Apache-2.0',
    entry_points={
        # One entry point per law: its name is the law's (guidance.mode, --guidance).
        'aff_sitl.guidance_laws': [
            'pd_range = aff_pd_range.law:PD_RANGE',
        ],
    },
)
