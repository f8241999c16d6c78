from setuptools import find_packages, setup

package_name = 'aff_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={'aff_common.ros': ['fastdds_profile.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='AFF SITL developers',
    maintainer_email='aff-sitl@example.org',
    description=('Shared code of the AFF SITL: ROS-free math (units, frames, quaternions, LOS '
                 'geometry, SHL neural network, configuration checks) and aff_common.ros, the '
                 'one message-conversion boundary and the SimNode base.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)
