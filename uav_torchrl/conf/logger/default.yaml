# @package logger
tensorboard: true
