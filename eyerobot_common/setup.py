from setuptools import find_packages, setup

package_name = 'eyerobot_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['*.params.yaml']},  # the nodes' parameter schemas
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='eyerobot maintainers',
    maintainer_email='maintainers@eyerobot.example.com',
    description='The shared ROS glue: graph table, QoS, node main, parameters, messages.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [],
    },
)
