"""Front doors to the model file: other robot descriptions in, a model file out."""
