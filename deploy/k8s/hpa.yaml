# Optional: scale on queue depth. Needs a metrics adapter (e.g. prometheus-adapter) that
# exposes sscregd's `sscreg_queue_depth` gauge as the pods metric `sscreg_queue_depth`
# (every replica reports the shared queue, so the average is the queue).
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: sscregd
  labels: {app: sscregd}
spec:
  scaleTargetRef: {apiVersion: apps/v1, kind: Deployment, name: sscregd}
  minReplicas: 2
  maxReplicas: 8
  metrics:
    - type: Pods
      pods:
        metric: {name: sscreg_queue_depth}
        target: {type: AverageValue, averageValue: "2"}
