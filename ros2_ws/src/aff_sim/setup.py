from glob import glob

from setuptools import find_packages, setup

package_name = 'aff_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={'aff_sim.helicopter': ['params/*.yaml'],  # helicopter parameter sets
                  'aff_sim': ['scenarios/*.yaml']},  # scenario files (climb_box)
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='AFF SITL developers',
    maintainer_email='aff-sitl@example.org',
    description=('The simulated world: the leader trajectory, the follower plant (point mass '
                 'and 6-DOF helicopter) and the datalink between its flight computers, with '
                 'their nodes.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'downlink_node = aff_sim.downlink_node:main',
            'leader_node = aff_sim.leader_node:main',
            'plant_node = aff_sim.plant_node:main',
            'uplink_node = aff_sim.uplink_node:main',
        ],
        # The built-in plant models, the fidelity levels (docs/plugins.md).
        'aff_sitl.plants': [
            'point_mass = aff_sim.plant_backends:POINT_MASS',
            'helicopter = aff_sim.plant_backends:HELICOPTER',
        ],
    },
)
