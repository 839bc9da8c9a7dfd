"""gustcli.plants"""
