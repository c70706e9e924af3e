"""Build the tf2_msgs/msg/TFMessage type support into a pip environment that has none.

The ROS 2 Jazzy wheels on PyPI carry the rosidl generators but no tf2_msgs, and rclpy
needs a compiled type support to publish /tf and /tf_static over DDS. This generates the
C, Fast DDS and Python code of tf2_msgs/msg/TFMessage.msg (shipped in
shimmy_ros/core/formats/definitions) with the rosidl
generators (called as Python, as rosidl_cli would) and compiles it with the system's
C/C++ compiler into the environment, laid out as the wheels lay out their packages:
``lib/libtf2_msgs__*.so`` (on the wheels' LD_LIBRARY_PATH), the ``tf2_msgs`` Python package
in site-packages, and ``share/tf2_msgs/msg``. Nothing is written outside the environment
and the build folder it is given (deleted afterwards unless --keep-build).

Usage: python scripts/build_tf2_msgs.py [--prefix VENV] [--force]. Exits 0 when the type is
already importable (a ROS install's own tf2_msgs, or an earlier build) unless --force.
"""

import argparse
import contextlib
import io
import os
import pathlib
import shutil
import subprocess
import sys
import sysconfig
import tempfile

PACKAGE = 'tf2_msgs'
HERE = pathlib.Path(__file__).resolve().parent
MSG_DIR = HERE.parent / 'shimmy_ros' / 'core' / 'formats' / 'definitions' / 'share' / PACKAGE


def type_support_importable():
    """Return True when tf2_msgs/msg/TFMessage imports with a type support."""
    code = ('from tf2_msgs.msg import TFMessage\n'
            'TFMessage.__class__.__import_type_support__()\n'
            'assert TFMessage.__class__._TYPE_SUPPORT is not None\n')
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, check=False)
    return done.returncode == 0


def generate(build, prefix):
    """Run the rosidl generators of the ROS at ``prefix``; return each part's folder."""
    os.environ['AMENT_PREFIX_PATH'] = os.pathsep.join(
        [str(prefix)] + [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
                         if p])
    from rosidl_generator_c.cli import GenerateC
    from rosidl_generator_py.cli import GeneratePython
    from rosidl_typesupport_c.cli import GenerateCTypesupport
    from rosidl_typesupport_fastrtps_c.cli import GenerateFastRTPSCTypesupport
    from rosidl_typesupport_introspection_c.cli import GenerateIntrospectionCTypesupport
    files = [f'{MSG_DIR}:msg/TFMessage.msg']
    includes = [str(prefix / 'share')]
    parts = {
        'c': (GenerateC, build / 'include' / PACKAGE),
        'fastrtps_c': (GenerateFastRTPSCTypesupport, build / 'include' / PACKAGE),
        # its tf_message__type_support.c would overwrite the C generator's: a folder of its own
        'introspection_c': (GenerateIntrospectionCTypesupport,
                            build / 'introspection' / PACKAGE),
        'typesupport_c': (GenerateCTypesupport, build / 'typesupport_c'),
        'py': (GeneratePython, build / 'py' / PACKAGE),
    }
    # the generators print every file they read and write, and rosidl_cli warns about the
    # wheels' duplicate entry points: keep that out of the setup log unless a step fails
    log = io.StringIO()
    with contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
        try:
            for name, (extension, out) in parts.items():
                extension(name).generate(PACKAGE, files, includes, output_path=out)
        except Exception:
            sys.stderr.write(log.getvalue())
            raise
    return {name: out for name, (_, out) in parts.items()}


def compile_all(build, prefix, parts):
    """Compile the generated code into shared libraries and the Python extension."""
    inc = prefix / 'include'
    lib = prefix / 'lib'
    include_flags = ['-I', str(build / 'include'), '-I', str(build / 'introspection')] + [
        f'-I{inc / name}' for name in (
            'rosidl_runtime_c', 'rosidl_typesupport_interface', 'rosidl_typesupport_c',
            'rosidl_typesupport_fastrtps_c', 'rosidl_typesupport_fastrtps_cpp',
            'rosidl_typesupport_introspection_c', 'rosidl_runtime_cpp',
            'rosidl_dynamic_typesupport',
            'rcutils', 'rmw', 'fastcdr', 'geometry_msgs', 'std_msgs', 'builtin_interfaces',
            'type_description_interfaces', 'service_msgs')]
    include_flags.append(f'-I{inc}')
    common = ['-shared', '-fPIC', '-O2', f'-L{lib}', f'-Wl,-rpath,{lib}'] + include_flags
    detail = parts['c'] / 'msg' / 'detail'
    out = build / 'lib'
    out.mkdir()

    def link(name, sources, libs, compiler='cc', extra=()):
        target = out / name
        command = [compiler, *common, *extra, *map(str, sources), '-o', str(target),
                   f'-L{out}'] + [f'-l{x}' for x in libs]
        subprocess.run(command, check=True)
        return target

    link('libtf2_msgs__rosidl_generator_c.so', sorted(detail.glob('*.c')),
         ['geometry_msgs__rosidl_generator_c', 'rosidl_runtime_c', 'rcutils'])
    link('libtf2_msgs__rosidl_typesupport_fastrtps_c.so',
         [detail / 'tf_message__type_support_c.cpp'],
         ['tf2_msgs__rosidl_generator_c', 'geometry_msgs__rosidl_typesupport_fastrtps_c',
          'geometry_msgs__rosidl_generator_c', 'rosidl_typesupport_fastrtps_c',
          'rosidl_typesupport_fastrtps_cpp', 'fastcdr', 'rmw', 'rosidl_runtime_c', 'rcutils'],
         compiler='c++', extra=['-std=c++17'])
    link('libtf2_msgs__rosidl_typesupport_introspection_c.so',
         sorted((parts['introspection_c'] / 'msg' / 'detail').glob('*.c')),
         ['tf2_msgs__rosidl_generator_c', 'geometry_msgs__rosidl_typesupport_introspection_c',
          'rosidl_runtime_c'])
    link('libtf2_msgs__rosidl_typesupport_c.so',
         sorted(parts['typesupport_c'].glob('msg/*.cpp')),
         ['tf2_msgs__rosidl_generator_c', 'rosidl_typesupport_c', 'rosidl_runtime_c',
          'rcpputils', 'rcutils'],
         compiler='c++', extra=['-std=c++17'])
    py = parts['py']
    import numpy
    python_flags = [f'-I{sysconfig.get_paths()["include"]}', f'-I{numpy.get_include()}']
    link('libtf2_msgs__rosidl_generator_py.so', sorted((py / 'msg').glob('*_s.c')),
         ['tf2_msgs__rosidl_generator_c', 'geometry_msgs__rosidl_generator_py',
          'geometry_msgs__rosidl_generator_c', 'rosidl_runtime_c'], extra=python_flags)
    link(f'{PACKAGE}_s__rosidl_typesupport_c.so',
         [py / f'_{PACKAGE}_s.ep.rosidl_typesupport_c.c'],
         ['tf2_msgs__rosidl_generator_py', 'tf2_msgs__rosidl_typesupport_c',
          'tf2_msgs__rosidl_generator_c', 'rosidl_runtime_c'], extra=python_flags)
    return out


def install(prefix, parts, libs):
    """Copy the libraries, the Python package and the definition into the environment."""
    (prefix / 'lib').mkdir(parents=True, exist_ok=True)
    for so in libs.glob('libtf2_msgs__*.so'):
        shutil.copy2(so, prefix / 'lib' / so.name)
    site = pathlib.Path(sysconfig.get_paths(vars={'base': str(prefix),
                                                  'platbase': str(prefix)})['purelib'])
    target = site / PACKAGE
    if target.exists():
        shutil.rmtree(target)
    py = parts['py']
    shutil.copytree(py, target, ignore=shutil.ignore_patterns('*.c', 'tmp'))
    shutil.copy2(libs / f'{PACKAGE}_s__rosidl_typesupport_c.so', target)
    share = prefix / 'share' / PACKAGE / 'msg'
    share.mkdir(parents=True, exist_ok=True)
    shutil.copy2(MSG_DIR / 'msg' / 'TFMessage.msg', share)
    for made in (parts['c'] / 'msg').rglob('*.json'):
        shutil.copy2(made, share)
    for made in (parts['c'] / 'tmp' / 'msg').glob('*.idl'):
        shutil.copy2(made, share)
    index = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
    index.mkdir(parents=True, exist_ok=True)
    (index / PACKAGE).touch()


def main(argv=None):
    """Build and install; exit 0 when done or not needed, 1 when the build failed."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--prefix', type=pathlib.Path, default=pathlib.Path(sys.prefix),
                        help="the environment to install into (default: this Python's)")
    parser.add_argument('--force', action='store_true', help='build even if importable')
    parser.add_argument('--keep-build', type=pathlib.Path, default=None,
                        help='build in this folder and keep it (default: a temporary one)')
    args = parser.parse_args(argv)
    if not args.force and type_support_importable():
        print('tf2_msgs: already importable, nothing to build')
        return 0
    prefix = args.prefix.resolve()
    with tempfile.TemporaryDirectory(prefix='tf2_msgs_build_') as scratch:
        build = args.keep_build.resolve() if args.keep_build else pathlib.Path(scratch)
        build.mkdir(parents=True, exist_ok=True)
        try:
            ros = pathlib.Path(sys.prefix)
            parts = generate(build, ros)
            libs = compile_all(build, ros, parts)
            install(prefix, parts, libs)
        except (OSError, subprocess.CalledProcessError, ImportError, RuntimeError) as exc:
            print(f'tf2_msgs: build failed ({exc}); /tf is then recorded but not published')
            return 1
    if not type_support_importable():
        print('tf2_msgs: built, but the type support does not import')
        return 1
    print(f'tf2_msgs: TFMessage type support built into {prefix}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
