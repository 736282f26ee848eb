"""Model file -> validated model -> CasADi expressions of the rigid-body dynamics."""
