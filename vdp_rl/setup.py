from glob import glob

from setuptools import find_packages, setup

package_name = 'vdp_rl'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/checkpoints', glob('checkpoints/*.pt')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='vdp-control developers',
    maintainer_email='vdp-control@users.noreply.github.com',
    description='The model-free baseline: a SAC policy trained in the loop\'s gymnasium '
                'environment, and its controller node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'rl = vdp_rl.rl_node:main',
        ],
    },
)
