from glob import glob

from setuptools import find_packages, setup

package_name = 'vdp_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/layouts', glob('layouts/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='vdp-control developers',
    maintainer_email='vdp-control@users.noreply.github.com',
    description='Launch and parameter files, the run launcher, sweeps, the vdp command, analysis.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'composed = vdp_bringup.composed:main',
            'worker = vdp_bringup.worker:main',
            'vdp = vdp_bringup.cli:main',
        ],
    },
)
