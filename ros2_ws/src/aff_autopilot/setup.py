from glob import glob

from setuptools import find_packages, setup

package_name = 'aff_autopilot'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='AFF SITL developers',
    maintainer_email='aff-sitl@example.org',
    description=('Autopilots: point-mass trajectory tracker and the Johnson-Kannan adaptive '
                 'helicopter autopilot.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'autopilot_node = aff_autopilot.autopilot_node:main',
        ],
        # The built-in autopilots, one per plant model (docs/plugins.md).
        'aff_sitl.autopilots': [
            'point_mass = aff_autopilot.autopilot_tick:POINT_MASS',
            'helicopter = aff_autopilot.autopilot_tick:HELICOPTER',
        ],
    },
)
