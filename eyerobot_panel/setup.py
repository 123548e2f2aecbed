from setuptools import find_packages, setup

package_name = 'eyerobot_panel'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    # the page (read with importlib.resources) and the node's parameter schema
    package_data={package_name: ['web/*', '*.params.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools', 'aiohttp', 'numpy'],
    zip_safe=True,
    maintainer='eyerobot maintainers',
    maintainer_email='maintainers@eyerobot.example.com',
    description='The web panel: the seed\'s GUI in a browser, served by the graph.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'eyerobot-panel = eyerobot_panel.panel_node:main',
        ],
    },
)
