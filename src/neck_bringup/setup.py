"""Install the neck_bringup package the ament_python way (console scripts in lib/<pkg>)."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'neck_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        # The project's parameter files live in config/ at the repository root.
        ('share/' + package_name + '/config', glob('../../config/*.yaml')),
        ('share/' + package_name + '/config/protocols', glob('../../config/protocols/*.yaml')),
        ('share/' + package_name + '/config/sweeps', glob('../../config/sweeps/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Neck project maintainers',
    maintainer_email='neck-maintainers@example.org',
    description='Graph runner, bag tools, validator and experiments of the simulated neck.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'runner = neck_bringup.runner:main',
            'recorder = neck_bringup.recorder_node:main',
            'demo_talker = neck_bringup.demo_nodes:talker_main',
            'demo_listener = neck_bringup.demo_nodes:listener_main',
            'validator = neck_bringup.validator_node:main',
            'experiment = neck_bringup.experiment_node:main',
            'sweep = neck_bringup.sweep:main',
            'sweep_studies = neck_bringup.sweep_studies:main',
        ],
    },
)
