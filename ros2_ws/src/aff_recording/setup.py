from setuptools import find_packages, setup

package_name = 'aff_recording'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='AFF SITL developers',
    maintainer_email='aff-sitl@example.org',
    description=('Recording and analysis: the MCAP recorder node, bag reading and writing, '
                 'replay, run summaries and the paper-style figures.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'recorder_node = aff_recording.recorder_node:main',
        ],
    },
)
