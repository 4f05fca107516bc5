"""Shipped trained models (package data): t2fnn_trained.json is the controller's default."""
