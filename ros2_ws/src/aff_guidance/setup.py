from glob import glob

from setuptools import find_packages, setup

package_name = 'aff_guidance'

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
    description=('Adaptive neural-network velocity-command formation guidance (Moon et al., '
                 'AHS 2007) with baselines.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'guidance_node = aff_guidance.guidance_node:main',
        ],
        # The built-in guidance laws, found as every plug-in law is (docs/plugins.md).
        'aff_sitl.guidance_laws': [
            'adaptive = aff_guidance.laws:ADAPTIVE',
            'proportional = aff_guidance.laws:PROPORTIONAL',
            'acceleration = aff_guidance.laws:ACCELERATION',
        ],
    },
)
