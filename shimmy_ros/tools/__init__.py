"""Command-line tools of shimmy_ros (console entry points)."""
