from setuptools import find_packages, setup

package_name = 'eyerobot_control'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['*.params.yaml']},  # the nodes' parameter schemas
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools', 'numpy'],
    zip_safe=True,
    maintainer='eyerobot maintainers',
    maintainer_email='maintainers@eyerobot.example.com',
    description='Control laws, the delta node, the controller node and the jog CLI.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'eyerobot-controller = eyerobot_control.controller_node:main',
            'eyerobot-delta = eyerobot_control.delta_node:main',
            'eyerobot-jog = eyerobot_control.jog:main',
            'eyerobot-ctl = eyerobot_control.ctl:main',
        ],
        # The control laws, by the name the controller's `law` takes (laws.py).
        'eyerobot.control_laws': [
            'rcm = eyerobot_control.laws:RcmLaw',
            'jacobian = eyerobot_control.laws:JacobianLaw',
            'delta_ik = eyerobot_control.laws:DeltaIkLaw',
        ],
    },
)
