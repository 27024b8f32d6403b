# The store's URL, kept out of the manifests and command lines: the workers read it from the
# ROADWATCH_DB environment variable. Replace the example before applying (or create it with
# `kubectl create secret generic roadwatch-db --from-literal=url=postgres://...`).
apiVersion: v1
kind: Secret
metadata:
  name: roadwatch-db
type: Opaque
stringData:
  url: postgres://roadwatch:CHANGE-ME@postgres.roadwatch.svc:5432/roadwatch
