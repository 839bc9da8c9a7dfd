"""gustcli.stages"""
