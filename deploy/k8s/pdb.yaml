# Keep one replica serving through voluntary disruptions; the one stopped drains on SIGTERM
# (terminationGracePeriodSeconds) and re-queues what it could not finish.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: sscregd
  labels: {app: sscregd}
spec:
  minAvailable: 1
  selector:
    matchLabels: {app: sscregd}
