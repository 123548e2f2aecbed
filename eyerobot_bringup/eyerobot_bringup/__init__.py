"""Bringing the whole eyerobot graph up and judging the run: orchestration, on top of
every other package.

    demo   `eyerobot-demo`: enter the eye, trace a shape, record, report
"""
