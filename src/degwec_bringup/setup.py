"""ament_python package degwec_bringup: the launch file of the DEG-WEC system (no Python
modules; what it starts and how is decided by :mod:`degwec_system.launch_plan`)."""

from glob import glob

from setuptools import setup

PACKAGE = 'degwec_bringup'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=[],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='DEG-WEC MPC maintainers',
    maintainer_email='degwec-maintainers@users.noreply.github.com',
    description='Launch file of the DEG-WEC system.',
    license='Apache-2.0',
    python_requires='>=3.10',
)
