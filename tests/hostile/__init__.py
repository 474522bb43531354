"""Hostile input, every command: one line on stderr and exit 2, no traceback, nothing left
behind, inputs untouched; and the defects of the hostile-input run, each closed.

Every case runs the command as a user would (CliRunner) in a folder of its own, and
:func:`check_run` asserts the contract of ``auvid: error:``: exit 2 with at most two lines on
stderr and no traceback, no file created, changed or left half-written (no temporary file
anywhere), or the documented success.
"""
