"""ament_python package degwec_foxglove: also installable with pip into a virtual environment."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'degwec_foxglove'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/layouts', glob('layouts/*.json')),
    ],
    # rclpy and the message packages come from the ROS distribution (or the
    # ros-jazzy-* wheels); only plain Python dependencies are listed here.
    install_requires=['setuptools', 'foxglove-sdk'],
    # `colcon test` runs pytest on test/ (the package's pure-core tests)
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='DEG-WEC MPC maintainers',
    maintainer_email='degwec-maintainers@users.noreply.github.com',
    description=('Live view of the DEG-WEC system in Foxglove: every topic served over the '
                 'Foxglove WebSocket protocol with its ros2msg schema and CDR payload, and the '
                 'Foxglove layout of the system.'),
    license='Apache-2.0',
    python_requires='>=3.10',
    entry_points={
        'console_scripts': [
            'degwec-foxglove = degwec_foxglove.nodes.foxglove_node:main',
        ],
    },
)
