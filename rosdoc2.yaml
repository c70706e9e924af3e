## rosdoc2 configuration (named in package.xml): the Sphinx project lives in docs/, not doc/.
type: 'rosdoc2 config'
version: 1

---

settings:
    # a Python package: no C++ headers for Doxygen
    always_run_doxygen: false
    enable_breathe: false
    enable_exhale: false

builders:
    - sphinx: {
        name: 'shimmy_ros',
        sphinx_sourcedir: 'docs',
        output_dir: ''
    }
