"""Install neck_muscle_allocator the ament_python way (console scripts in lib/<pkg>)."""

from setuptools import find_packages, setup

package_name = 'neck_muscle_allocator'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['data/*.npz', 'data/*.csv', 'data/*.yaml', 'data/*.md']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='Neck project maintainers',
    maintainer_email='neck-maintainers@example.org',
    description='Static neck model, 258-muscle load-sharing QP, MVC and the allocator node.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'allocator = neck_muscle_allocator.allocator_node:main',
        ],
    },
)
