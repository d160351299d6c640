"""ISE: Implicit State Estimation via Video Replanning (Ko et al., arXiv 2510.17315), as a DVC pipeline.

`import ise` is cheap: heavy dependencies (torch, mujoco, metaworld, transformers, mlflow) are imported
inside the functions that need them.
"""

__version__ = "0.1.0"
