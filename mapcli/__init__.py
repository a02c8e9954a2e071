"""mapcli: Movement Assessment Primitives for force-interaction skills.

The pipeline, one module per step:

    logs          read MCAP logs and pick the wrench, pose and goal streams
    runs          shape them into a normalized, goal-relative run (npz)
    alignment     DTW-align a run onto a reference run's time steps
    model/        one Gaussian Process per wrench axis (seed eqs. 1-4)
    features      similarity features between two sets of GPs (seed eqs. 5-6)
    classifier    Gaussian Naive Bayes on the features (seed eqs. 7-8)
    model_store   the model directory: manifest, hashes, atomic writes
    station       fit-demo, train and assess as library calls
    cli           the thin command-line layer over all of the above
"""

__version__ = "0.1.0"
