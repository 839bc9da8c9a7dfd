"""gustcli.sim"""
