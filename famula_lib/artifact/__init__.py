"""The artifact's machinery: running the notebooks headlessly (papermill, nbval) and checking their parameters."""
