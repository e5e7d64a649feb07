from setuptools import find_packages, setup

package_name = 'vdp_gym'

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
    description='The forced van der Pol loop as a gymnasium environment, for model-free '
                'reinforcement learning: the plant\'s dynamics, grid and perturbations.',
    license='Apache-2.0',
)
