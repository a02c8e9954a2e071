"""The wrench model: one Gaussian Process per wrench axis (seed eqs. 1-4).

Modules, lowest first (each imports only those above it)::

    numerics   Cholesky with jitter fallback, log-determinant, BLAS thread control,
               job_count, thread_map
    axes       the six wrench axes (AXES), constant/live axes, axis columns
    kernel     input scaling and embedding, squared distances, the kernel object KERNEL
               (eq. 3: evaluates itself, names its hyperparameters and their bounds)
    optimise   the log marginal likelihood (eq. 4), grid screen and L-BFGS-B polish
    gp         the records AxisGP and WrenchModel: WrenchModel.fit, .predict (posterior
               mean/std/cov), .to_dict/.from_dict (the wrench_model.joblib payload)

Import from the module that defines a name (``from mapcli.model.gp import WrenchModel``).
"""
