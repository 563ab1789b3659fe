"""ament_python package degwec_estimator: also installable with pip into a virtual environment."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'degwec_estimator'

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
    install_requires=['setuptools', 'numpy', 'casadi'],
    # `colcon test` runs pytest on test/ (the package's pure-core tests)
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='DEG-WEC MPC maintainers',
    maintainer_email='degwec-maintainers@users.noreply.github.com',
    description=('State and excitation estimator of the DEG-WEC flap (Kalman filter on the '
                 'flap model with an excitation model) and its ROS 2 node.'),
    license='Apache-2.0',
    python_requires='>=3.10',
    entry_points={
        'console_scripts': [
            'degwec-estimator = degwec_estimator.nodes.estimator_node:main',
        ],
    },
)
