"""ament_python package degwec_plant: also installable with pip into a virtual environment."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'degwec_plant'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={'degwec_plant': ['data/*.yaml', 'data/*.csv']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/config/seas', sorted(glob('config/seas/*.yaml')
                                                     + glob('config/seas/*.csv'))),
    ],
    # rclpy and the message packages come from the ROS distribution (or the
    # ros-jazzy-* wheels); only plain Python dependencies are listed here.
    install_requires=['setuptools', 'numpy', 'casadi', 'pyyaml'],
    # `colcon test` runs pytest on test/ (the package's pure-core tests)
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='DEG-WEC MPC maintainers',
    maintainer_email='degwec-maintainers@users.noreply.github.com',
    description=('DEG-WEC flap model, wave excitation and forecast (pure core) with '
                 'the wave and plant ROS 2 nodes.'),
    license='Apache-2.0',
    python_requires='>=3.10',
    entry_points={
        'console_scripts': [
            'degwec-wave = degwec_plant.nodes.wave_node:main',
            'degwec-plant = degwec_plant.nodes.plant_node:main',
        ],
    },
)
