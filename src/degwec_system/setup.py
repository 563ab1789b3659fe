"""ament_python package degwec_system: also installable with pip into a virtual environment."""

from setuptools import find_packages, setup

PACKAGE = 'degwec_system'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    # rclpy and the message packages come from the ROS distribution (or the
    # ros-jazzy-* wheels); only plain Python dependencies are listed here.
    install_requires=['setuptools', 'numpy', 'pyyaml'],
    # `colcon test` runs pytest on test/ (the package's pure-core tests)
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='DEG-WEC MPC maintainers',
    maintainer_email='degwec-maintainers@users.noreply.github.com',
    description=('The DEG-WEC system as a whole: the scenario, the offline closed loop, the node '
                 'processes of degwec run with their supervision, and the launch plan.'),
    license='Apache-2.0',
    python_requires='>=3.10',
    entry_points={
        'console_scripts': [],
    },
)
