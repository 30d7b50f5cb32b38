"""Reports: records in the field's units, figures and the HTML report, written atomically.

Studies write through it and the command line prints with it; it imports no layer above the
studies.
"""
