"""An out-of-tree LOS sensor model for the AFF SITL: a radar-like sensor (docs/plugins.md)."""

from setuptools import find_packages, setup

setup(
    name='aff_radar_los',
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    # aff_common: the ConfigError, the registry this model registers with, the LOS geometry.
    install_requires=['aff_common'],
    zip_safe=True,
    maintainer='AFF SITL developers',
    maintainer_email='aff-sitl@example.org',
    description='A LOS sensor whose range noise grows with the range: an example plug-in.',
    license='Apache-2.0',
    entry_points={
        # One entry point per model: its name is the model's (los_sensor.model).
        'aff_sitl.los_sensors': [
            'radar = aff_radar_los.model:RADAR',
        ],
    },
)
