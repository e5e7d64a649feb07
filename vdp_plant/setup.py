from setuptools import find_packages, setup

package_name = 'vdp_plant'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/dds', ['dds/fastdds.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='vdp-control developers',
    maintainer_email='vdp-control@users.noreply.github.com',
    description='The loop foundation: the van der Pol plant, the loop protocol, the MCAP recorder.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'plant = vdp_plant.plant_node:main',
            'recorder = vdp_plant.recorder_node:main',
        ],
    },
)
