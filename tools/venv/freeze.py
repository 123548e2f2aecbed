"""Print `name==version` for every distribution pip installed in this environment.

`pip freeze` also lists the egg-info metadata that the ROS wheels carry inside
them (`rclpy==7.1.5`, `std_msgs==5.3.6`, ...): those are not PyPI packages of
those names, and pinning them would only mislead. A distribution that pip
installed has an INSTALLER file saying so; editable installs (ours) are left out.
"""

import importlib.metadata


def main() -> None:
    pins = set()
    for dist in importlib.metadata.distributions():
        installer = (dist.read_text('INSTALLER') or '').strip()
        editable = dist.read_text('direct_url.json') is not None
        name = dist.metadata['Name']
        if installer == 'pip' and not editable and name.lower() != 'pip':
            pins.add(f'{name}=={dist.version}')
    print('\n'.join(sorted(pins, key=str.lower)))


if __name__ == '__main__':
    main()
