# @package _global_
# The full Table 4: the default budget and 5 seeds per learner (the schema's methods and seeds).
