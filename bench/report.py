"""Write one benchmark's section into BENCHMARKS.md between its own markers.

The implementation lives in gcs/studies/report.py so that the installed ``drca-gcs`` commands
can use it too; this module keeps the bench scripts' import path.
"""

from gcs.studies.report import HEADER, write_section

__all__ = ["HEADER", "write_section"]
