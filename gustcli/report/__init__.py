"""gustcli.report"""
