"""ament_python package degwec_bag: also installable with pip into a virtual environment."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'degwec_bag'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
    ],
    # rclpy and the message packages come from the ROS distribution (or the
    # ros-jazzy-* wheels); only plain Python dependencies are listed here.
    install_requires=['setuptools', 'numpy', 'pyyaml', 'mcap', 'zstandard', 'lz4'],
    # `colcon test` runs pytest on test/ (the package's pure-core tests)
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='DEG-WEC MPC maintainers',
    maintainer_email='degwec-maintainers@users.noreply.github.com',
    description=('rosbag2-compatible MCAP bags without rclpy (writer, reader, repair, metadata, '
                 'QoS) and the recorder and replay ROS 2 nodes of the DEG-WEC system.'),
    license='Apache-2.0',
    python_requires='>=3.10',
    entry_points={
        'console_scripts': [
            'degwec-recorder = degwec_bag.nodes.recorder_node:main',
            'degwec-replay = degwec_bag.nodes.replay_node:main',
        ],
    },
)
