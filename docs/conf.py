"""Sphinx configuration of the shimmy_ros documentation (Markdown pages through myst-parser).

Built as ROS 2 packages build theirs: ``rosdoc2 build --package-path .`` reads ``rosdoc2.yaml``
(named in package.xml), which points its Sphinx builder at this directory; without rosdoc2,
``.venv/bin/python -m sphinx -W -b html docs docs/_build/html``. test/test_docs.py builds it
with warnings as errors.
"""

project = 'shimmy_ros'
author = 'shimmy_ros developers'
copyright = '2026, shimmy_ros developers'   # noqa: A001 (the name Sphinx reads)
release = '0.1.0'

extensions = ['myst_parser', 'sphinx.ext.mathjax']
source_suffix = {'.md': 'markdown'}
root_doc = 'index'
exclude_patterns = ['_build', 'Thumbs.db', '.DS_Store']
# $...$ and $$...$$ math, amsmath environments, and an anchor for every heading down to ###,
# so that page.md#a-heading links resolve (the test checks them against these slugs)
myst_enable_extensions = ['dollarmath', 'amsmath']
myst_heading_anchors = 3
html_theme = 'alabaster'
html_static_path = []
