# With one replica on a ReadWriteOnce volume a voluntary disruption must stop it: allow it,
# and let SIGTERM drain (terminationGracePeriodSeconds). With the PostgreSQL store and
# several replicas this becomes minAvailable: 1.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: sscregd
  labels: {app: sscregd}
spec:
  maxUnavailable: 1
  selector:
    matchLabels: {app: sscregd}
