from setuptools import find_packages, setup

package_name = 'eyerobot_foxglove'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['*.params.yaml']},  # the nodes' parameter schemas
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/layouts', ['layouts/eyerobot.json']),
    ],
    install_requires=['setuptools', 'foxglove-sdk'],
    zip_safe=True,
    maintainer='eyerobot maintainers',
    maintainer_email='maintainers@eyerobot.example.com',
    description='The live Foxglove bridge: topics, services and parameters over WebSocket.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'eyerobot-foxglove = eyerobot_foxglove.bridge_node:main',
        ],
    },
)
