# Recorded files: a Job of queue workers (the work-queue pattern: no completions, parallelism
# workers). Enqueue first with `roadwatch queue add --db ... /data/videos/*.mp4`; each pod claims
# jobs (FOR UPDATE SKIP LOCKED, lease renewed while working) and exits once none is queued or
# running (--until-done). A pod that dies mid-job loses its lease, and another pod takes the job
# over. The files must be where every pod sees them: here a shared read-only volume at /data.
apiVersion: batch/v1
kind: Job
metadata:
  name: roadwatch-queue
spec:
  parallelism: 4
  backoffLimit: 20
  template:
    metadata:
      labels: {app: roadwatch, role: queue-worker}
    spec:
      restartPolicy: OnFailure
      containers:
        - name: roadwatch
          image: roadwatch:latest
          args: ["worker", "--queue", "--until-done", "--lease", "60", "--threads", "1",
                 "--out", "/var/lib/roadwatch/out"]
          env:
            - name: ROADWATCH_DB
              valueFrom: {secretKeyRef: {name: roadwatch-db, key: url}}
          resources:
            requests: {cpu: "1", memory: 256Mi}
            limits: {memory: 1Gi}
          volumeMounts:
            - {name: videos, mountPath: /data, readOnly: true}
            - {name: out, mountPath: /var/lib/roadwatch/out}
      volumes:
        - name: videos
          persistentVolumeClaim: {claimName: roadwatch-videos, readOnly: true}
        - name: out
          emptyDir: {}
