# @package logger
# TensorBoard and MLflow (a file store in the run folder unless logger.mlflow_uri is set).
defaults:
  - default
  - _self_
mlflow: true
