from setuptools import find_packages, setup

package_name = 'eyerobot_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', ['config/eyerobot.yaml',
                                               'config/fastdds_network.xml']),
        ('share/' + package_name + '/config/sweeps', ['config/sweeps/example.yaml']),
    ],
    install_requires=['setuptools', 'numpy'],
    zip_safe=True,
    maintainer='eyerobot maintainers',
    maintainer_email='maintainers@eyerobot.example.com',
    description='Bringing the whole graph up: the demo, experiments and sweeps of them.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'eyerobot-demo = eyerobot_bringup.demo:main',
            'eyerobot-launch = eyerobot_bringup.launch:main',
            'eyerobot-sweep = eyerobot_bringup.sweep:main',
        ],
    },
)
