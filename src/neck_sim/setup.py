"""Install the neck_sim package the ament_python way (console scripts in lib/<pkg>)."""

from setuptools import find_packages, setup

package_name = 'neck_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['data/*.csv', 'data/*.yaml', 'data/*.md', 'data/HYOID_LICENSE',
                                 'data/meshes/*.stl', 'data/validation/*.csv',
                                 'data/validation/*.md']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='Neck project maintainers',
    maintainer_email='neck-maintainers@example.org',
    description='Musculoskeletal neck model in MuJoCo: data, builder, physics, sim node.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'simulator = neck_sim.sim_node:main',
        ],
    },
)
