from setuptools import find_packages, setup

package_name = 'eyerobot_kinematics'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['robot.yaml', 'scene.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools', 'numpy', 'pyyaml'],
    zip_safe=True,
    maintainer='eyerobot maintainers',
    maintainer_email='maintainers@eyerobot.example.com',
    description='Eye-robot kinematics in pure Python and numpy (no ROS).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [],
    },
)
