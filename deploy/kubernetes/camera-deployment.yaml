# One Deployment per camera (copy this one per [[cameras]] id: here "north"). One replica with
# the Recreate strategy: a camera is never run by two pods at once; Kubernetes restarts a pod
# that dies, and the run it left is marked incomplete in the store.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: roadwatch-north
  labels: {app: roadwatch, camera: north}
spec:
  replicas: 1
  strategy: {type: Recreate}
  selector:
    matchLabels: {app: roadwatch, camera: north}
  template:
    metadata:
      labels: {app: roadwatch, camera: north}
    spec:
      terminationGracePeriodSeconds: 30
      containers:
        - name: roadwatch
          image: roadwatch:latest
          args: ["worker", "--cameras", "/etc/roadwatch/cameras.toml", "--camera", "north",
                 "--out", "/var/lib/roadwatch/out"]
          env:
            - name: ROADWATCH_DB
              valueFrom: {secretKeyRef: {name: roadwatch-db, key: url}}
          resources:
            requests: {cpu: "1", memory: 256Mi}
            limits: {memory: 1Gi}
          volumeMounts:
            - {name: cameras, mountPath: /etc/roadwatch, readOnly: true}
            - {name: out, mountPath: /var/lib/roadwatch/out}
      volumes:
        - name: cameras
          configMap: {name: roadwatch-cameras}
        - name: out
          emptyDir: {}
