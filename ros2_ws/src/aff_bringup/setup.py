from setuptools import find_packages, setup

package_name = 'aff_bringup'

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
    description=('What starts and drives a run: the graph table, run configuration, '
                 'orchestrator, demo, resim, the in-process loop and the aff-sitl command.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'aff-sitl = aff_bringup.cli:main',
        ],
    },
)
