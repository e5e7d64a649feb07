from setuptools import find_packages, setup

package_name = 'vdp_controllers'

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
    maintainer='vdp-control developers',
    maintainer_email='vdp-control@users.noreply.github.com',
    description="The paper's FF, FB and C controllers of the van der Pol loop.",
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'ff = vdp_controllers.ff_node:main',
            'fb = vdp_controllers.fb_node:main',
            'c = vdp_controllers.c_node:main',
            'mpc = vdp_controllers.mpc_node:main',
            'ampc = vdp_controllers.ampc_node:main',
            'plugin = vdp_controllers.plugin_node:main',
        ],
    },
)
