"""ament_python package degwec_experiments: also installable with pip into a virtual
environment."""

from setuptools import find_packages, setup

PACKAGE = 'degwec_experiments'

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
    install_requires=['setuptools', 'numpy', 'matplotlib', 'mcap', 'mcap-ros2-support'],
    # `colcon test` runs pytest on test/ (the package's pure-core tests)
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='DEG-WEC MPC maintainers',
    maintainer_email='degwec-maintainers@users.noreply.github.com',
    description=("The paper's experiments (ground truth, horizon, Pareto, weight and forecast "
                 'studies on a parallel, resumable case runner) and the report of a recorded '
                 'run.'),
    license='Apache-2.0',
    python_requires='>=3.10',
    entry_points={
        'console_scripts': [],
    },
)
