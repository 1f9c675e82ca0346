# An mlflow tracking server (artifacts served by the server): tracking=server tracking.uri=http://host:5000
uri: http://127.0.0.1:5000
experiment: surgforce-${dataset.name}
artifact_location: null
