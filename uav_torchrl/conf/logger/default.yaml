# @package logger
# Besides metrics.csv and curves.png (always written), TorchRL's loggers (torchrl.record.loggers), each into
# the run folder by default. logger=wandb / logger=mlflow switch one on; or set the keys one by one.
tensorboard: true        # <run>/tensorboard
wandb: false             # <run>/wandb (pip install 'uav-torchrl[wandb]')
mlflow: false            # <run>/mlruns, or mlflow_uri (pip install 'uav-torchrl[mlflow]')
project: uav-torchrl     # the wandb project and the mlflow experiment
wandb_mode: offline      # offline: sync later with `wandb sync <run>/wandb/offline-run-*`; online
mlflow_uri: null         # e.g. http://localhost:5000; null: a file store in the run folder (`mlflow ui --backend-store-uri <run>/mlruns`)
