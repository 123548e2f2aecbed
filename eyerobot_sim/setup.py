from setuptools import find_packages, setup

package_name = 'eyerobot_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['physics.yaml', '*.params.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools', 'numpy', 'pybullet', 'pyyaml'],
    zip_safe=True,
    maintainer='eyerobot maintainers',
    maintainer_email='maintainers@eyerobot.example.com',
    description='PyBullet eye-robot simulator: URDF, scene and simulator node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'eyerobot-urdf = eyerobot_sim.urdf_cli:main',
            'eyerobot-render = eyerobot_sim.render_cli:main',
            'eyerobot-sim = eyerobot_sim.sim_node:main',
        ],
    },
)
