from glob import glob

from setuptools import find_packages, setup

package_name = 'aff_sensors'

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
    description='Simulated passive LOS sensor, navigation sensors and the navigation EKF.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'los_sensor_node = aff_sensors.los_sensor_node:main',
            'navigation_node = aff_sensors.navigation_node:main',
            'sensors_node = aff_sensors.sensors_node:main',
            'ekf_node = aff_sensors.ekf_node:main',
        ],
        # The built-in LOS sensor model, found as every plug-in model is (docs/plugins.md).
        'aff_sitl.los_sensors': [
            'standard = aff_sensors.los_sensor:STANDARD',
        ],
    },
)
